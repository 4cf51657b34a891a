# One chunk (at most 1 MB) of a bulk payload: weights as safetensors bytes, or a
# distillation buffer. The receiver reassembles chunks by transfer_id, checks the
# SHA-256 of the whole payload, and asks again for missing chunks (BulkRequest).
string transfer_id
# What the payload is, e.g. "weights/safetensors" or "distill/buffer".
string kind
# Free-form metadata of the payload (JSON), e.g. the task and head layout.
string metadata
uint32 index
uint32 count
uint64 total_bytes
# SHA-256 of the whole payload, in the last chunk (index count - 1); zeros in the
# others (the sender hashes as it sends), or the same hash in every chunk.
uint8[32] sha256
uint8[] data
