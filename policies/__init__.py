"""Learned guidance: D4PG training, the shipped policy and its evaluation."""
