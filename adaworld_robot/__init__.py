"""adaworld_robot: see DESIGN.md."""
