"""Input readers: what mbuild reads from users and the data root."""
