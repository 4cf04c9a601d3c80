"""The mission: its phases, their transitions (data), and the state machine system."""
