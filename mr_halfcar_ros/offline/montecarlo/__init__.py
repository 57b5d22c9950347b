"""`mr-halfcar-montecarlo`: quality indices over uncertain vehicles and roads, on Dask.

spec (the uncertainty file) -> sampling (qmc draws, one ModelParams per vehicle) -> work (one
vehicle's sweep as one batch; a chunk of vehicles = one Dask task) -> execute (in process, a
LocalCluster or a running scheduler) -> outputs (tables) and figures; cli ties them together.
"""
