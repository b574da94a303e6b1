"""Bo105 individual blade control (Brillante, Morandini & Mantegazza 2015, 2016)."""
