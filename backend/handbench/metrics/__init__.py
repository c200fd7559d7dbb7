"""The paper's outcome measures (§II.E.3) and the synchronisation of the two systems."""
