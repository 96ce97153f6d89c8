# Parameters of the `recorder` node (docs/REPORTS.md). The topic list defaults to every topic
# of a flight (anfitsmc_ros/nodes/qos.py TOPIC_TYPES) plus `bridge/state` when it is published;
# give `topics: ['name:package/msg/Type', ...]` here or with -p to record others.
recorder:
  ros__parameters:
    queue_depth: 5000        # messages per topic held by the subscription while the bag is written
    flush_period_s: 0.5      # s (wall clock): the open MCAP chunk is closed and flushed this often,
                             # so a SIGKILL loses at most this much of the flight
    drain_timeout_s: 2.0     # s: after SIGINT/SIGTERM, queued messages are still written for up to this long
