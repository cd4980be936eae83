"""What the study scripts of bench/ share: running `miburi` stages and writing their sections."""
