"""Node plumbing shared by every package of the catheter stack (no model, no hardware)."""
