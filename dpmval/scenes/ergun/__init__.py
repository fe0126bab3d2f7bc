"""The Ergun pressure-drop scenes: the fixed-bed points and the settle (``scene``), and the
fluidized windows read from bed runs (``fluidized``)."""
