"""The recorder's topic table: the QoS each topic is stored with in the file."""

from fes_sim.recording import QosProfile
from fes_sim.ros.qos import LOCKSTEP_QOS
from fes_sim.ros.recorded_topics import offered, RECORDED_TOPICS
from fes_sim.sim.lockstep.recorder_rules import Rule


def test_each_topic_is_stored_with_the_qos_its_publishers_offer():
    stored = {t.topic: t.recorded_qos for t in RECORDED_TOPICS}
    lockstep = QosProfile(durability='volatile', depth=LOCKSTEP_QOS.depth)
    assert stored['joint_states'] == stored['fes/muscle_states'] == lockstep
    assert stored['fes/stimulation'] == lockstep
    assert stored['robot_description'] == stored['/tf_static'] == \
        QosProfile(durability='transient_local', depth=1)
    assert stored['/tf'] == QosProfile(durability='transient_local', depth=LOCKSTEP_QOS.depth)
    assert stored['fes/run_state'] == QosProfile(durability='transient_local', depth=10)
    # As use_sim_time nodes subscribe to /clock, for playback.
    assert stored['/clock'] == QosProfile(reliability='best_effort', depth=1)
    assert stored['diagnostics'] == QosProfile()
    assert offered(LOCKSTEP_QOS) == lockstep


def test_every_topic_is_recorded_once_with_a_log_time_rule():
    topics = [t.topic for t in RECORDED_TOPICS]
    assert len(topics) == len(set(topics)) == 9
    assert {t.rule for t in RECORDED_TOPICS} == set(Rule)
