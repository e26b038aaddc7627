"""The experiment protocols: grids of evaluation runs on Ray (`harl-aim compare`), the paper's
reproduction with its traced runs (`reproduce`), and the HV-share sweep (`sweep`)."""
