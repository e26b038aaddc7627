"""Tables and plots, drawn only from saved records."""
