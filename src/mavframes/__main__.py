from mavframes.cli import main

main()
