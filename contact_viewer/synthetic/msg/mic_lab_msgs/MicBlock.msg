# One block of contact-microphone samples, as a lab's own driver might publish it: the
# fixture of contact-viewer's "any message with one numeric sample array" (no sample rate,
# no channel count in it; they come from the reader's options).
std_msgs/Header header   # stamp: the time of the block's first sample
int32 seq                # block number, from 0
int16[] samples          # interleaved 16-bit samples of every channel
