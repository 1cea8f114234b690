"""One run of a scene: the run loop (`runner`: set up, step to the end time, write the outputs
and summary.json), its control (`control`: progress, stop requests, wall-clock checkpoints) and
the perforation analysis of its particle state (`analysis`, on the geometry of `pieces`)."""
