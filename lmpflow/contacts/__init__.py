"""Contacts: one sample's touching pairs, their statistics and their changes (pure, on arrays)."""
