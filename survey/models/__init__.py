"""Shipped model weights and their cards (`survey.counting.model_card`); data only."""
