"""data_gen: see DESIGN.md."""
