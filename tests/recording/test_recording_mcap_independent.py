"""Every message of an MCAP weld bag decodes with the independent mcap + mcap_ros2 readers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from fpj_common import topics
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.synthetic import SyntheticWeld


def test_every_message_decodes_with_mcap_ros2(mcap_bag: Path, weld: SyntheticWeld) -> None:
    (storage,) = mcap_bag.glob("*.mcap")
    counts: dict[str, int] = {}
    with WeldBagReader(mcap_bag) as ours:
        expected = {
            (m.topic, m.log_time_ns): ours.decode(m)
            for m in ours.messages([topics.AXIS_STATE, topics.FORCE_TORQUE])
        }
    with storage.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(weld.messages)
        for channel in summary.channels.values():
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
            assert "offered_qos_profiles" in channel.metadata
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema is not None and schema.encoding == "ros2msg"
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            key = (channel.topic, message.log_time)
            if key in expected:
                ref = expected[key]
                assert decoded.header.stamp.sec == ref.header.stamp.sec
                assert decoded.header.stamp.nanosec == ref.header.stamp.nanosec
                if channel.topic == topics.AXIS_STATE:
                    assert decoded.seam_position_mm == ref.seam_position_mm
                    assert decoded.weld_id == ref.weld_id
                else:
                    np.testing.assert_array_equal(decoded.axial_force_n, ref.axial_force_n)
    assert counts == {t: weld.count(t) for t in topics.WELD_TOPICS}
