/* QEMU's mps2-an500 (Cortex-M7): 4 MiB of ZBT SSRAM at 0x00000000 (code, used as flash) and
 * 4 MiB at 0x20000000 (data). The whole regions are used, so that the example keeps running
 * while the inference path's memory changes; the run prints what it really needs (static RAM
 * from `size`, peak stack from the paint pattern), which is what a real part must provide. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
