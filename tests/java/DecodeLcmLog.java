// Decodes an lcm-logger log with the project's Java types (insat_lcmtypes.jar), as lcm-spy does:
//   java -cp lcm.jar:insat_lcmtypes.jar:. DecodeLcmLog LOG CHANNEL=CLASS...
// Prints "CHANNEL CLASS decoded N" per mapping; exits 1 if any event on a mapped channel fails to decode.
import java.io.EOFException;
import java.lang.reflect.Constructor;
import java.util.LinkedHashMap;
import java.util.Map;

public class DecodeLcmLog {
  public static void main(String[] args) throws Exception {
    if (args.length < 2) {
      System.err.println("usage: DecodeLcmLog LOG CHANNEL=CLASS...");
      System.exit(2);
    }
    Map<String, Constructor<?>> decoders = new LinkedHashMap<>();
    Map<String, Integer> counts = new LinkedHashMap<>();
    for (int i = 1; i < args.length; i++) {
      String[] kv = args[i].split("=", 2);
      decoders.put(kv[0], Class.forName(kv[1]).getConstructor(byte[].class));
      counts.put(kv[0], 0);
    }
    lcm.logging.Log log = new lcm.logging.Log(args[0], "r");
    int failures = 0;
    while (true) {
      lcm.logging.Log.Event event;
      try {
        event = log.readNext();
      } catch (EOFException end) {
        break;
      }
      Constructor<?> decoder = decoders.get(event.channel);
      if (decoder == null) continue;
      try {
        decoder.newInstance((Object) event.data);
        counts.put(event.channel, counts.get(event.channel) + 1);
      } catch (Exception e) {
        failures++;
        System.err.println("cannot decode an event on " + event.channel + ": " + e.getCause());
      }
    }
    for (Map.Entry<String, Integer> e : counts.entrySet()) {
      System.out.println(e.getKey() + " " + decoders.get(e.getKey()).getDeclaringClass().getName() + " decoded " + e.getValue());
    }
    System.exit(failures == 0 ? 0 : 1);
  }
}
