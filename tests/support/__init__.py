"""Test support: flights whose truth is known independently of mavframes (JSBSim)."""
