"""Gymnasium and PettingZoo adapters of the tasks."""
