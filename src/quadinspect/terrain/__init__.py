"""Parametric scenario generators and the highway site."""
