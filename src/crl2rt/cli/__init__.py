"""Thin command-line entry points: parse, load config, wire, run."""
