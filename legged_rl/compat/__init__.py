"""Small shims for third-party packages whose pinned versions disagree with each other."""
