#!/bin/sh
# Checks the V4L2 ioctl capture path (feature `v4l`) against the kernel's vivid test driver in a
# throw-away QEMU guest (TCG, no network: `-nic none`), for machines without /dev/video*.
# Needs: apt-get install --no-install-recommends qemu-system-x86 linux-image-amd64 busybox-static cpio
# Takes about a minute after the build. Exit status 0 when every check passed.
set -eu
cd "$(dirname "$0")/.."
KVER=$(ls /lib/modules | sort | tail -1)
cargo build -p evshutter-rig --features v4l --example v4l2_probe --release
BIN=target/release/examples/v4l2_probe
ROOT=$(mktemp -d)
trap 'rm -rf "$ROOT"' EXIT
mkdir -p "$ROOT/bin" "$ROOT/proc" "$ROOT/sys" "$ROOT/dev" "$ROOT/mods"
cp /bin/busybox "$ROOT/bin/busybox"
cp "$BIN" "$ROOT/probe"
for lib in $(ldd "$BIN" | grep -oE '/[^ ]+\.so[^ ]*'); do
    mkdir -p "$ROOT$(dirname "$lib")"
    cp -L "$lib" "$ROOT$lib"
done
i=0
for m in $(modprobe -S "$KVER" --show-depends vivid | awk '{print $2}'); do
    cp "$m" "$ROOT/mods/$(printf %02d $i)-$(basename "$m")"
    i=$((i + 1))
done
cat > "$ROOT/init" <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev
for m in /mods/*.ko; do insmod "$m" || echo "insmod $m failed"; done
echo "=== YUYV"; /probe /dev/video0 YUYV 640 480 5
echo "=== GREY"; /probe /dev/video0 GREY 640 480 3
echo "=== bad size"; /probe /dev/video0 YUYV 641 479 1
echo "=== done"
poweroff -f
INIT
chmod +x "$ROOT/init"
(cd "$ROOT" && find . | cpio -o -H newc 2>/dev/null | gzip -1) > "$ROOT.initrd.gz"
OUT=$(timeout 300 qemu-system-x86_64 -accel tcg -cpu max -m 1024 -kernel "/boot/vmlinuz-$KVER" \
    -initrd "$ROOT.initrd.gz" -append "console=ttyS0 quiet panic=-1" -nographic -no-reboot \
    -nic none -serial stdio -monitor none 2>&1 | tr -d '\r')
rm -f "$ROOT.initrd.gz"
echo "$OUT" | grep -E '^(===|opened|configure|frame|stats|error)'
fail=0
check() { echo "$OUT" | grep -qE "$1" || { echo "MISSING: $1"; fail=1; }; }
check 'NegotiatedFormat \{ format: Yuyv, width: 640, height: 480, stride: 1280 \}'
check 'frame id 4 .* lost_before 0 bytes 921600'
check 'NegotiatedFormat \{ format: Mono8, width: 640, height: 480, stride: 640 \}'
check 'frame id 2 .* lost_before 0 bytes 307200'
check 'setting `size` = 641x479: the driver offers 640x480 instead'
check '=== done'
exit $fail
