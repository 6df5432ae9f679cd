Header header
int32 num_channels
int32 sample_rate
string subtype