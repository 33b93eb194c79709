"""Trained models shipped as package data (``*.pt`` checkpoints)."""
