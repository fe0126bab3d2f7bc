"""The two-particle collision scene: parameters and rendering (``scene``), the paper's 37
cases as data, the backend registry and oblique-impact results."""
