"""The fluidized-bed scene (the Goldschmidt bed): parameters and rendering (``scene``), the
reducer that runs beside the solver, saved states, collection, the momentum budget and the
figures. Empty on purpose: importing one of them loads only what it needs."""
