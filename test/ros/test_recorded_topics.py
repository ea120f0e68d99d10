"""The recorder's topic table: the QoS each topic is stored with in the file."""

from fes_sim.recording import QosProfile
from fes_sim.ros.qos import LOCKSTEP_QOS
from fes_sim.ros.recorded_topics import offered, RECORDED_TOPICS, recorded_topics
from fes_sim.sim.lockstep.recorder_rules import Rule


def test_each_topic_is_stored_with_the_qos_its_publishers_offer():
    stored = {t.topic: t.recorded_qos for t in recorded_topics(has_floor=True)}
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
    assert stored['fes/contact/right_foot'] == stored['fes/contact/left_foot'] == lockstep
    assert offered(LOCKSTEP_QOS) == lockstep


def test_every_topic_is_recorded_once_with_a_log_time_rule():
    topics = [t.topic for t in RECORDED_TOPICS]
    assert len(topics) == len(set(topics)) == 9
    on_floor = recorded_topics(has_floor=True)
    assert [t.topic for t in on_floor] == topics + ['fes/contact/right_foot',
                                                    'fes/contact/left_foot']
    assert recorded_topics(has_floor=False) == RECORDED_TOPICS
    # An EMG topic of the voluntary drives (named twice: recorded once), the M-wave's.
    everything = recorded_topics(True, ['emg', 'emg'], m_wave=True)
    assert [t.topic for t in everything] == [t.topic for t in on_floor] + [
        'emg', 'fes/mwave', 'fes/mwave/p2p']
    assert [t.rule for t in everything[-3:]] == [Rule.ARRIVAL, Rule.REPORT, Rule.REPORT]
    assert {t.rule for t in everything} == set(Rule)
