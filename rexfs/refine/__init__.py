"""Polishing the winners continuously: the trust-region loop, its SCP step and its BMI step."""
