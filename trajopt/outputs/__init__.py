"""What a solve produces and how it is checked: the reference export, the
manoeuvre's facts, the audit, the simulator check, report figures and
output-file checks."""
