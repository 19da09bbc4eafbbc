# Dask settings of campaign workers (study.campaign.engine's docstring says why and what they save).
# The engine's local cluster uses them; for workers of an existing cluster:
#   DASK_CONFIG=study/campaign/dask-worker.yaml dask worker tcp://SCHEDULER:8786 --nthreads 1
distributed:
  nanny:
    pre-spawn-environ:
      MALLOC_TRIM_THRESHOLD_: null  # null: the nanny does not set it (setting it turns off glibc's dynamic mmap threshold)
  worker:
    profile:
      enabled: false  # no statistical profiler sampling every thread every 10 ms
