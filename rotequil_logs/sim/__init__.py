"""Simulator of the paper's system and writers for every supported format."""
