/* MPS2 AN386 (Cortex-M4F) as QEMU models it: code memory at 0, SRAM at 0x20000000. RAM is sized
   like a mid-range M4F part so the check would fail where a real controller would. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
  /* External RAM, as a controller adds for a model larger than its internal RAM (table tennis
     with 60 components); neither loaded nor zeroed at start. */
  EXTRAM : ORIGIN = 0x20100000, LENGTH = 1M
}

SECTIONS
{
  .extram (NOLOAD) : ALIGN(4)
  {
    *(.extram .extram.*);
    . = ALIGN(4);
  } > EXTRAM
} INSERT AFTER .bss;
