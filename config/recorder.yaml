# Parameters of the `recorder` node (docs/REPORTS.md). The topic list defaults to every topic
# of a flight (anfitsmc_ros/nodes/qos.py TOPIC_TYPES) plus `bridge/state` when it is published;
# give `topics: ['name:package/msg/Type', ...]` here or with -p to record others.
/**/recorder:
  ros__parameters:
    queue_depth: 10000       # messages per topic the subscription holds while the bag is written: a
                             # whole 20 s flight at 250 Hz (5001 steps) fits twice, however fast it runs
    flush_period_s: 0.25     # s (wall clock): the open MCAP chunk is closed, flushed and fsynced
                             # when it is this old ...
    flush_chunk_bytes: 262144  # ... or this big: a SIGKILL loses only what the recorder took after
                             # the last flush (docs/REPORTS.md section 2)
    fsync: true              # fsync at each flush: the bag also survives a crash of the OS
    drain_timeout_s: 8.0     # s: after SIGINT/SIGTERM, queued messages are still written until none came
                             # for 0.2 s, at most this long (inside fly's 10 s SIGINT grace period)
