"""Shipped configs (training and missions), importable as package data ``uavnav.configs``."""
