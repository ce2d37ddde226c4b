"""The project's Fast DDS profile: applied unless a site profile is set, and it sets the
reliable repair timing the README and benchmarks/bench_link.py rely on."""
import xml.etree.ElementTree as ET

from utm_auv_common import dds

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _duration(el) -> float:
    return int(el.find('p:sec', NS).text) + int(el.find('p:nanosec', NS).text) * 1e-9


def test_profile_is_applied_unless_one_is_set():
    env = dds.apply_profile({})
    assert env == {v: str(dds.PROFILE) for v in dds.VARIABLES}
    site = {'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/site.xml'}
    assert dds.apply_profile(dict(site)) == site
    assert dds.PROFILE.is_file()


def test_profile_repairs_within_a_tenth_of_a_second():
    root = ET.parse(dds.PROFILE).getroot()
    writer = root.find('p:data_writer', NS)
    reader = root.find('p:data_reader', NS)
    assert writer.get('is_default_profile') == 'true' and reader.get('is_default_profile') == 'true'
    assert _duration(writer.find('p:times/p:heartbeatPeriod', NS)) == 0.1
    assert _duration(writer.find('p:times/p:nackResponseDelay', NS)) <= 0.01
    assert _duration(reader.find('p:times/p:heartbeatResponseDelay', NS)) <= 0.01
    # Nothing but timing: the QoS policies stay those of the code.
    assert {c.tag.split('}')[1] for c in writer} == {'times'}
    assert {c.tag.split('}')[1] for c in reader} == {'times'}
