"""Bring-up: process groups, the observer node, catheter_demo and its figure."""
