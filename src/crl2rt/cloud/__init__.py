"""The cloud side: torch networks, replay, composer, learner, weight export, checkpoints."""
