"""Force-closure synthesis (Dai-Majumdar-Tedrake): shapes, the BMI program, Q1 quality and its SOS bound."""
