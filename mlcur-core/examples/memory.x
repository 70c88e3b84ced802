/* A mid-range Cortex-M4F part (512 KiB flash, 128 KiB RAM). Change it to your board's. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
