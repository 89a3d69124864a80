// A DDS type support that moves already-serialized CDR bytes.
//
// Plugins hand the host CDR bytes across the C ABI, and the host hands
// received bytes to plugins unchanged, so the host never needs the C++ object
// in between. Fast DDS still needs, per type, a name, a maximum size, key
// extraction and the type object; those are taken from the generated type
// support this wraps, so remote participants see exactly the generated type.
#pragma once

#include <fastdds/dds/topic/TopicDataType.hpp>

#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

namespace earmag::dds {

// The sample a CdrPassthroughType reads and writes: CDR with its 4-byte
// encapsulation header, as on the wire.
struct CdrSample {
  std::vector<uint8_t> bytes;
};

class CdrPassthroughType : public eprosima::fastdds::dds::TopicDataType {
 public:
  // Takes ownership of the generated type support of the same type.
  explicit CdrPassthroughType(std::unique_ptr<eprosima::fastdds::dds::TopicDataType> generated);
  ~CdrPassthroughType() override;

  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override;
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override;
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override;
  void* createData() override;
  void deleteData(void* data) override;
  bool getKey(void* data, eprosima::fastrtps::rtps::InstanceHandle_t* handle,
              bool force_md5 = false) override;

 private:
  std::unique_ptr<eprosima::fastdds::dds::TopicDataType> generated_;
  // The generated getKey writes into a shared member buffer; Fast DDS may call
  // it from a writer thread and a reader thread at once.
  std::mutex key_mutex_;
  void* key_object_ = nullptr;  // the generated type's message getKey decodes into, under key_mutex_
};

}  // namespace earmag::dds
