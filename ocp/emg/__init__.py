"""EMG: the seed's processing chain and a synthetic subject made from CMEs."""
