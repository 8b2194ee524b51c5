"""phyre-ros on top of everything: the command line (parses and prints only), the launcher, the
graph runs (launch, replay), the study and its report."""
