"""vp2_eval: planning with world models on the VP2 tasks; see DESIGN.md."""
