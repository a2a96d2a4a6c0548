"""vp2_eval: see DESIGN.md."""
