#include "external_poses.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <variant>

#include <flatbuffers/flatbuffers.h>

#include <argraph/bag/mcap_reader.h>
#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>

namespace argraph::tracker {

namespace {

bool starts_with_mcap_magic(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[sizeof bag::mcap::kMagic] = {};
  in.read(magic, sizeof magic);
  return in.gcount() == static_cast<std::streamsize>(sizeof magic) &&
         std::memcmp(magic, bag::mcap::kMagic, sizeof magic) == 0;
}

Result<ExternalRecording, ExternalPosesError> read_mcap(const std::string& path,
                                                        const std::string& topic) {
  auto reader = bag::StreamReader::open(path);
  if (!reader)
    return fail(ExternalPosesError::kIo, "external_poses " + path + ": " + reader.error().message);
  ExternalRecording out;
  std::map<std::uint16_t, bag::mcap::Schema> schemas;
  std::map<std::uint16_t, bag::mcap::Channel> channels;
  std::size_t bad_messages = 0;
  std::string first_bad;
  auto bad = [&](const std::string& why) {
    if (bad_messages++ == 0) first_bad = why;
  };
  auto add = [&](const foxglove::FrameTransform& tf, const bag::mcap::Message& m) {
    auto T = convert::pose(tf);
    if (!T) return bad(T.error().message);
    calib::StampedPose p;
    p.stamp_ns = tf.timestamp()
                     ? std::int64_t(tf.timestamp()->sec()) * 1000000000 + tf.timestamp()->nsec()
                     : std::int64_t(m.log_time_ns);
    p.child_frame = tf.child_frame_id() ? tf.child_frame_id()->str() : "";
    p.parent_frame = tf.parent_frame_id() ? tf.parent_frame_id()->str() : "";
    if (p.child_frame.empty()) return bad("a transform without child_frame_id");
    p.T_world_child = *T;
    out.poses.push_back(std::move(p));
  };
  while (true) {
    auto rec = reader->next();
    if (!rec) {
      out.warnings.push_back("read up to the damage: " + rec.error().message);
      break;
    }
    if (!*rec) break;
    const auto& record = (*rec)->record;
    if (const auto* s = std::get_if<bag::mcap::Schema>(&record)) {
      schemas[s->id] = *s;
    } else if (const auto* c = std::get_if<bag::mcap::Channel>(&record)) {
      channels[c->id] = *c;
    } else if (const auto* m = std::get_if<bag::mcap::Message>(&record)) {
      auto ch = channels.find(m->channel_id);
      if (ch == channels.end()) continue;
      if (!topic.empty() && ch->second.topic != topic) continue;
      auto sc = schemas.find(ch->second.schema_id);
      if (sc == schemas.end() || ch->second.message_encoding != "flatbuffer") continue;
      const std::string& type = sc->second.name;
      flatbuffers::Verifier v(m->data.data(), m->data.size());
      if (type == "foxglove.FrameTransforms") {
        if (!foxglove::VerifyFrameTransformsBuffer(v)) {
          bad("a foxglove.FrameTransforms message on " + ch->second.topic + " fails verification");
          continue;
        }
        const auto* msg = foxglove::GetFrameTransforms(m->data.data());
        if (msg->transforms())
          for (const auto* tf : *msg->transforms()) add(*tf, *m);
      } else if (type == "foxglove.FrameTransform") {
        if (!v.VerifyBuffer<foxglove::FrameTransform>(nullptr)) {
          bad("a foxglove.FrameTransform message on " + ch->second.topic + " fails verification");
          continue;
        }
        add(*flatbuffers::GetRoot<foxglove::FrameTransform>(m->data.data()), *m);
      }
    }
  }
  if (bad_messages)
    out.warnings.push_back(std::to_string(bad_messages) +
                           " transforms skipped (first: " + first_bad + ")");
  if (out.poses.empty()) {
    std::string have;
    for (const auto& [id, c] : channels) {
      auto sc = schemas.find(c.schema_id);
      have += (have.empty() ? "" : ", ") + c.topic + " (" +
              (sc == schemas.end() ? "no schema" : sc->second.name) + ")";
    }
    return fail(ExternalPosesError::kParse,
                "external_poses " + path +
                    ": no foxglove.FrameTransforms or foxglove.FrameTransform messages" +
                    (topic.empty() ? "" : " on " + topic) +
                    "; its channels: " + (have.empty() ? "none" : have));
  }
  std::stable_sort(out.poses.begin(), out.poses.end(),
                   [](const calib::StampedPose& a, const calib::StampedPose& b) {
                     return a.stamp_ns < b.stamp_ns;
                   });
  return out;
}

}  // namespace

Result<ExternalRecording, ExternalPosesError> read_external_poses(const std::string& path,
                                                                  const std::string& topic) {
  if (starts_with_mcap_magic(path)) return read_mcap(path, topic);
  auto csv = calib::read_pose_stream(path);
  if (!csv)
    return fail(csv.error().code == calib::Error::kIo ? ExternalPosesError::kIo
                                                      : ExternalPosesError::kParse,
                csv.error().message);
  ExternalRecording out;
  out.poses = std::move(*csv);
  return out;
}

}  // namespace argraph::tracker
