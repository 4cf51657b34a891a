# Asks the sender of transfer_id to send these chunks again (empty: all of them).
string transfer_id
string requester
uint32[] missing
