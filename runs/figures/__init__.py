"""Figure scripts: each writes PNG + PDF + CSV under results/figures/."""
