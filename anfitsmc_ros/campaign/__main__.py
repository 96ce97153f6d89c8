# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``python -m anfitsmc_ros.campaign``: see :mod:`anfitsmc_ros.campaign.cli`."""
import sys

from anfitsmc_ros.campaign.cli import main

if __name__ == '__main__':
    sys.exit(main())
