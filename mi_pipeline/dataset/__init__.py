"""Ground-truth dataset generation and the torch Dataset."""
