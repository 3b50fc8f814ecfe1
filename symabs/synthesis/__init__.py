"""Synthesis on the abstractions: robust per-agent games, cooperative plans, controllers."""
