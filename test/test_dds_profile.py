# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The Fast DDS profile fly gives its nodes (config/fastdds.xml), and when it is not given."""
from __future__ import annotations

import xml.etree.ElementTree as ElementTree

from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.flight.processes import child_env, use_dds_profile

PROFILE = config_dir() / 'fastdds.xml'
NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _duration_s(element) -> float:
    return int(element.find('p:sec', NS).text) + int(element.find('p:nanosec', NS).text) * 1e-9


def test_the_profile_sets_only_the_two_timings_as_default_profiles():
    root = ElementTree.parse(PROFILE).getroot()
    participant = root.find('p:participant', NS)
    writer = root.find('p:data_writer', NS)
    assert participant.get('is_default_profile') == 'true'
    assert writer.get('is_default_profile') == 'true'
    discovery = participant.find('p:rtps/p:builtin/p:discovery_config', NS)
    assert [child.tag.split('}')[1] for child in discovery] == ['leaseAnnouncement']
    assert _duration_s(discovery.find('p:leaseAnnouncement', NS)) == 0.25
    times = writer.find('p:times', NS)
    assert [child.tag.split('}')[1] for child in times] == ['heartbeatPeriod']
    assert _duration_s(times.find('p:heartbeatPeriod', NS)) == 0.05
    # Nothing else: transports, QoS and the rest stay rmw_fastrtps's.
    assert [child.tag.split('}')[1] for child in root] == ['participant', 'data_writer']


def test_the_nodes_get_the_profile_when_nobody_chose_one(monkeypatch, tmp_path):
    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    monkeypatch.delenv('FASTDDS_DEFAULT_PROFILES_FILE', raising=False)
    monkeypatch.chdir(tmp_path)
    assert child_env(42)['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(PROFILE)
    env: dict[str, str] = {}
    assert use_dds_profile(env, cwd=tmp_path) is True
    assert env == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(PROFILE)}


def test_a_profile_the_user_chose_is_kept(monkeypatch, tmp_path):
    for name in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        env = {name: '/their/profile.xml'}
        assert use_dds_profile(env, cwd=tmp_path) is False
        assert env == {name: '/their/profile.xml'}
    # Fast DDS reads DEFAULT_FASTRTPS_PROFILES.xml of the working directory when no variable
    # is set: pointing it elsewhere would drop that file.
    (tmp_path / 'DEFAULT_FASTRTPS_PROFILES.xml').write_text('<profiles/>')
    env = {}
    assert use_dds_profile(env, cwd=tmp_path) is False and env == {}
    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    monkeypatch.delenv('FASTDDS_DEFAULT_PROFILES_FILE', raising=False)
    monkeypatch.chdir(tmp_path)
    assert 'FASTRTPS_DEFAULT_PROFILES_FILE' not in child_env(42)
