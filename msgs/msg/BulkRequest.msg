# From a receiver of a bulk topic to its sender (on <topic>/request), one of:
# - ack false: send chunks of transfer_id again, these (empty: all of them;
#   an empty transfer_id: the sender's latest transfer, what a late joiner asks);
# - ack true (flow control): the requester holds chunks 0..received of
#   transfer_id in order; the sender keeps at most a window of chunks ahead.
string transfer_id
string requester
uint32[] missing
bool ack
uint32 received
