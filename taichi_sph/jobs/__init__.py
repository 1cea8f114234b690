"""Jobs made of runs: parameter `sweep`s, the `ballistic` limit V50, and the perforation
`analysis` of a run's particle state."""
