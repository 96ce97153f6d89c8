# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Reading flights back from rosbag2 (MCAP) bags, and repairing a bag whose recorder was killed.

    python -m anfitsmc_ros.bag --reindex BAG_DIR   # rebuild metadata.yaml + MCAP summary
    python -m anfitsmc_ros.bag BAG_DIR             # topics and counts

What a bag holds and how it is read: docs/REPORTS.md. ROS-free: rosbags and mcap only.
"""
from anfitsmc_ros.bag.info import (  # noqa: F401 (the package API)
    DISTURBANCE_TOPIC,
    FLIGHT_INFO_FILE,
    FLIGHT_INFO_KEY,
    INTERNALS_TOPIC,
    LOST_KEY,
    MOTOR_FAULTS_LAYOUT,
    MOTOR_FAULTS_TOPIC,
    BagError,
    TornBagError,
    flight_info,
    make_flight_info,
    recorder_parameters,
)
from anfitsmc_ros.bag.read import (  # noqa: F401 (the package API)
    Flight,
    MotorFaultTruth,
    log_to_internals,
    lost_messages,
    read_disturbance,
    read_flight,
    read_flight_info,
    read_flight_log,
    read_internals,
    read_messages,
    read_metadata,
    read_motor_faults,
    topic_counts,
)
from anfitsmc_ros.bag.repair import (  # noqa: F401 (the package API)
    MCAP_MAGIC,
    REINDEX_KEY,
    McapChannel,
    McapScan,
    McapSchema,
    reindex,
    reindex_record,
    scan_mcap,
)
from anfitsmc_ros.bag.write import (  # noqa: F401 (the package API)
    ROS_DISTRO,
    TYPE_HASH_KEY,
    flush_writer,
    open_chunk_bytes,
    open_writer,
    type_hash,
    write_internals_bag,
)
